# The learner of the supervisor (DESIGN "The learning loop"; thesis Algorithm 3).
# Loaded by harness_learning.learning.learners.load_learner_config; unknown keys are errors.
kind: bo                     # bo (trust-region Bayesian optimisation with a success model; README's learner protocol),
                             # ga (the thesis' genetic algorithm), cmaes (pycma over the mutable waypoints), random (uniform in the boxes)
                             # or profile (per-segment models of the force profile, per-waypoint trust regions shrunk where trials fail)
population: 8                # paths executed per generation (thesis: 8; ga, cmaes)
elite: 4                     # best paths kept and re-executed each generation (thesis: 4)
step: 0.01                   # [m] largest change of one coordinate in a mutation (ga), initial sigma (cmaes)
score_kind: peak_mean_variance   # squared (5.1), variance (5.7) or peak_mean_variance (chapter 6)
saturation_epsilon: 0.01     # relative improvement of the best mean score (0.01 = 1 %) ...
saturation_generations: 8    # ... over this many generations (G) below which learning stops
budget: 240                  # [trials] largest number of executed paths
seed: 0                      # seed of the learner's random source
batch: 4                     # paths per generation of bo and profile (new candidates and re-runs)
reruns: 1                    # bo: at most this many of them re-run the best paths (a best is a mean of >= 2 runs)
trust_region: 1.0            # bo: initial half-side of the trust region, share of each box (1: the whole box); profile: each waypoint's
