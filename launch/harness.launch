<?xml version="1.0"?>
<!-- Route the whole harness: learn the sub-paths of config/harness.yaml (route_harness
     board:=FILE: of the board's generated harness, run_dir/board_plan) in order,
     each in run_dir/TASK/ from the state the earlier sub-paths' learned paths leave, then the
     final run (each cable's learned sub-paths joined, one goal per cable, the top camera
     checking every insertion so far) and the harness report run_dir/report.md. sim:=true brings
     up launch/sim.launch; sim:=false needs launch/robot.launch running. resume:=true continues
     a stopped or crashed harness: finished sub-paths are skipped, the one in progress resumes
     from its checkpoint.
     On the robot (sim:=false) each sub-path's start is reached by moves from the state the
     last learning left (its learned path executed; a new cable: release, grasp at its start).
     A new harness starts from the harness start the operator prepared (nothing routed, the
     fingers closed on the first cable at its first sub-path's start). When the board's state
     is not known (resume:=true; the final run, which starts from the harness start with
     nothing routed) nothing moves: the harness supervisor logs, cable by cable, what must be
     routed and where the fingers must hold, and waits for the operator's
       rosservice call /harness_supervisor/start_ready
     (std_srvs/Trigger). rviz:=true opens rviz/harness.rviz: the board, the robot and
     /harness/harness_paths (every sub-path's initial path red, its learned path green once
     learned, the one being learned highlighted; in the final run the cable being routed). -->
<launch>
  <arg name="sim" default="true" doc="true: in the MuJoCo simulation (launch/sim.launch); false: on the robot stack"/>
  <arg name="run_dir" default="$(find harness_learning)/runs/harness" doc="harness directory: harness_state.json, one run directory per sub-path, final/final.jsonl, report.md"/>
  <arg name="budget" default="0" doc="[trials] per sub-path; 0: the learner config's (resume: each run's own)"/>
  <arg name="resume" default="false" doc="true: continue the harness in run_dir; false: start (run_dir must hold no harness nor trials)"/>
  <arg name="harness_config" default="$(find harness_learning)/config/harness.yaml" doc="cables in routing order and their sub-path tasks (route_harness board:=FILE without harness_config: the board's generated harness, run_dir/board_plan/harness.yaml)"/>
  <arg name="board" default="$(find harness_learning)/config/board.yaml" doc="sim:=true: the simulated board, cables and clips"/>
  <arg name="tasks_dir" default="$(find harness_learning)/config/tasks" doc="sim:=true: sim_node's task files (the harness config's)"/>
  <arg name="task_order" default="[spc1, spc2, tpc1, tpc2, epc1, epc2]" doc="sim:=true: sim_node's tasks in harness order (the harness config's)"/>
  <arg name="first_task" default="spc1" doc="the harness config's first sub-path: sim_node's start state"/>
  <arg name="seed" default="0" doc="seed of the learners and of the simulated sensor noise"/>
  <arg name="learner_config" default="$(find harness_learning)/config/learner.yaml" doc="learner kind, population, elite, step, score, budget"/>
  <arg name="learner" default="" doc="learner kind of every sub-path (ga, cmaes, bo, profile, random); empty: the learner config's"/>
  <arg name="evaluation_runs" default="2" doc="after each sub-path's learning, its initial and its learned path are each run this many times more (DIR/TASK/evaluation.jsonl; Table 6.1's I and R rows are their means); 0: none"/>
  <arg name="population" default="0" doc="paths per generation; 0: the learner config's"/>
  <arg name="elite" default="0" doc="best paths re-executed each generation; 0: the learner config's"/>
  <arg name="camera_config" default="$(find harness_learning)/config/camera.yaml" doc="camera parameters and clip regions"/>
  <arg name="rviz" default="false" doc="open rviz (rviz/harness.rviz) with the robot, the board and /harness/harness_paths: every sub-path's initial (red) and learned (green) path, the one being learned highlighted"/>
  <arg name="grasp_service" default="/gripper_adapter/grasp" doc="robot: std_srvs/Trigger closing the fingers"/>
  <arg name="release_service" default="/gripper_adapter/release" doc="robot: std_srvs/Trigger opening the fingers"/>

  <include if="$(arg sim)" file="$(find harness_learning)/launch/sim.launch">
    <arg name="task" value="$(arg first_task)"/>
    <arg name="board" value="$(arg board)"/>
    <arg name="tasks_dir" value="$(arg tasks_dir)"/>
    <arg name="task_order" value="$(arg task_order)"/>
    <arg name="rviz" value="false"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="respawn_server" value="true"/>
  </include>
  <param if="$(arg sim)" name="/camera_node/timeout" value="10.0"/>
  <!-- The harness supervisor sets these while it runs; a restarted sim_node (resume, on a
       master that outlived the last launch) starts from its own task's start. -->
  <param if="$(arg sim)" name="/sim_node/reset_state" value=""/>
  <param if="$(arg sim)" name="/sim_node/save_state_name" value="saved"/>

  <node pkg="harness_learning" type="harness" name="harness_supervisor" output="screen" required="true">
    <!-- One BLAS thread: the learner's matrices are small (≤ a few hundred rows) and share the
         cores with MuJoCo and the other nodes, where OpenBLAS's threads wait on each other (a
         100x100 solve took 32 ms instead of 0.18 ms under load; see scripts/env.sh). -->
    <env name="OPENBLAS_NUM_THREADS" value="$(optenv OPENBLAS_NUM_THREADS 1)"/>
    <param name="harness_config" value="$(arg harness_config)"/>
    <param name="run_dir" value="$(arg run_dir)"/>
    <param name="budget" value="$(arg budget)"/>
    <param name="resume" value="$(arg resume)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="learner" type="str" value="$(arg learner)"/>
    <param name="evaluation_runs" value="$(arg evaluation_runs)"/>
    <param name="population" value="$(arg population)"/>
    <param name="elite" value="$(arg elite)"/>
    <param name="learner_config" value="$(arg learner_config)"/>
    <param name="camera_config" value="$(arg camera_config)"/>
    <param name="sim" value="$(arg sim)"/>
    <param if="$(arg sim)" name="grasp_service" value="/sim_node/grasp"/>
    <param if="$(arg sim)" name="release_service" value="/sim_node/release"/>
    <param unless="$(arg sim)" name="grasp_service" value="$(arg grasp_service)"/>
    <param unless="$(arg sim)" name="release_service" value="$(arg release_service)"/>
  </node>

  <!-- The board for rviz on the robot (sim.launch brings its own, with the cables). -->
  <group unless="$(arg sim)">
    <node if="$(arg rviz)" pkg="harness_learning" type="board_markers" name="board_markers">
      <param name="cables_topic" value=""/>
    </node>
  </group>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find harness_learning)/rviz/harness.rviz"/>
</launch>
