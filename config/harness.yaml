# The harness (thesis ch. 6): the cables in routing order, each with its two sub-path tasks
# (config/tasks/<task>.yaml): sub-path 1 from where the bundle lies into its first clip,
# sub-path 2 on from sub-path 1's end (fingers still closed) into its second clip. The six
# sub-paths are learned in this order; in the final run each cable's two learned sub-paths
# are joined into one path. Checked before anything moves (harness_learning.harness).
tasks_dir: tasks           # relative to this file
cables:
  - {cable: spc, sub_paths: [spc1, spc2]}
  - {cable: tpc, sub_paths: [tpc1, tpc2]}
  - {cable: epc, sub_paths: [epc1, epc2]}
