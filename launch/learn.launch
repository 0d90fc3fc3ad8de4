<?xml version="1.0"?>
<!-- Learn one sub-path (thesis Algorithm 3): the supervisor with its learner, on the simulated
     board (sim:=true brings up launch/sim.launch) or on the robot stack already running
     (sim:=false: start launch/robot.launch first). The run directory gets trials.jsonl,
     checkpoint.json, best_path.yaml and, at the end, the report figures and table.
     roslaunch exits 0 even when a required node (sim_node, the supervisor) dies: run it as
     `rosrun harness_learning learn ARGS` for an exit status that says so (1: failed). -->
<launch>
  <arg name="task" default="spc1" doc="sub-path to learn: config/tasks/TASK.yaml"/>
  <arg name="sim" default="true" doc="true: learn in the MuJoCo simulation (includes launch/sim.launch); false: on the robot (launch/robot.launch running)"/>
  <arg name="rviz" default="false" doc="open rviz with the robot, the board and /harness/paths (red initial, grey explored, green best)"/>
  <arg name="budget" default="0" doc="[trials] largest number of executed paths; 0: the budget of the learner config (resume: the run's own)"/>
  <arg name="resume" default="false" doc="true: continue the run in run_dir from its checkpoint and trials; false: start from zero (run_dir must hold no trials)"/>
  <arg name="warm_start" default="" doc="a run directory of the same task (e.g. learn_offline's in simulation): a new run starts from its best path and its learner's final search step × warm_start_factor; another task or path shape is refused; ignored on resume"/>
  <arg name="warm_start_factor" default="1.0" doc="scale of the warm start's search step (CMA-ES sigma, BO trust region)"/>
  <arg name="seed" default="0" doc="seed of the learner's random source and of the simulated sensor noise"/>
  <arg name="run_dir" default="$(find harness_learning)/runs/$(arg task)" doc="run directory (created when missing)"/>
  <arg name="learner_config" default="$(find harness_learning)/config/learner.yaml" doc="learner kind, population, elite, step [m], score function, saturation, budget"/>
  <arg name="learner" default="" doc="learner kind for a new run: ga (the thesis' GA), cmaes, bo or random; empty: the learner config's kind (resume: the run's own)"/>
  <arg name="evaluation_runs" default="0" doc="after learning, the initial and the learned path are each run this many times more (evaluation.jsonl; the report's rows are their means); 0: none"/>
  <arg name="population" default="0" doc="paths per generation for a new run; 0: the learner config's"/>
  <arg name="elite" default="0" doc="best paths kept and re-executed each generation for a new run; 0: the learner config's"/>
  <arg name="camera_config" default="$(find harness_learning)/config/camera.yaml" doc="camera parameters and the clip regions [px] of the insertion check"/>
  <arg name="report" default="true" doc="write the report figures and table into run_dir when learning stops"/>
  <arg name="linger" default="false" doc="keep the supervisor (and its latched /harness/paths) up after learning stopped; false: the launch ends with it"/>
  <arg name="grasp_service" default="/gripper_adapter/grasp" doc="std_srvs/Trigger that closes the fingers on the bundle (robot; the simulation uses /sim_node/grasp)"/>
  <arg name="release_service" default="/gripper_adapter/release" doc="std_srvs/Trigger that opens the fingers (robot; the simulation uses /sim_node/release)"/>
  <arg name="use_move_to" default="true" doc="true: transit moves through /learning_server/move_to (collision-free): the picture pose (config/robot.yaml poses: picture) and, on the robot, the approach above each path's start; false: straight ExecutePath moves (lift, then the task's picture_position)"/>
  <arg name="realign" default="false" doc="true: before learning starts or resumes, call /alignment_node/realign (launches launch/alignment.launch; /alignment_node/calibrate must have been done before, its record in alignment_store_dir) and carry every executed path along with the board shift"/>
  <arg name="alignment_store_dir" default="$(find harness_learning)/runs/alignment" doc="the alignment node's store directory (alignment.yaml: the calibration record), used with realign:=true"/>
  <arg name="record" default="false" doc="true: write a rosbag of every trial to run_dir/bags/trial_NNNN.bag (wrench, contact force, joint states, the trajectory command, the camera mask); its path is in the trial's line of trials.jsonl"/>
  <arg name="respawn_server" default="true" doc="sim: restart the learning server when it dies (the supervisor waits for it, up to server_wait, and runs the interrupted trial again)"/>
  <arg name="server_wait" default="60.0" doc="[s] how long a lost learning server may take to come back (sim: it is respawned) before the supervisor gives up with exit status 1; the trial it interrupted is not scored but run again"/>

  <include if="$(arg sim)" file="$(find harness_learning)/launch/sim.launch">
    <arg name="task" value="$(arg task)"/>
    <arg name="rviz" value="false"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="respawn_server" value="$(arg respawn_server)"/>
  </include>

  <include if="$(arg realign)" file="$(find harness_learning)/launch/alignment.launch">
    <arg name="store_dir" value="$(arg alignment_store_dir)"/>
  </include>

  <!-- The simulated top camera runs at 2 Hz simulated time, slower than real time on a busy
       2-core machine: a new_static request waits for two frames. -->
  <param if="$(arg sim)" name="/camera_node/timeout" value="10.0"/>

  <node pkg="harness_learning" type="supervisor" name="supervisor" output="screen" required="true">
    <!-- One BLAS thread: the learner's matrices are small (≤ a few hundred rows) and share the
         cores with MuJoCo and the other nodes, where OpenBLAS's threads wait on each other (a
         100x100 solve took 32 ms instead of 0.18 ms under load; see scripts/env.sh). -->
    <env name="OPENBLAS_NUM_THREADS" value="$(optenv OPENBLAS_NUM_THREADS 1)"/>
    <param name="task_file" value="$(find harness_learning)/config/tasks/$(arg task).yaml"/>
    <param name="run_dir" value="$(arg run_dir)"/>
    <param name="learner_config" value="$(arg learner_config)"/>
    <param name="camera_config" value="$(arg camera_config)"/>
    <param name="budget" value="$(arg budget)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="population" value="$(arg population)"/>
    <param name="elite" value="$(arg elite)"/>
    <param name="learner" type="str" value="$(arg learner)"/>
    <param name="evaluation_runs" value="$(arg evaluation_runs)"/>
    <param name="resume" value="$(arg resume)"/>
    <param name="warm_start" value="$(arg warm_start)"/>
    <param name="warm_start_factor" value="$(arg warm_start_factor)"/>
    <param name="sim" value="$(arg sim)"/>
    <param name="report" value="$(arg report)"/>
    <param name="linger" value="$(arg linger)"/>
    <param name="use_move_to" value="$(arg use_move_to)"/>
    <param name="realign" value="$(arg realign)"/>
    <param name="alignment_record" value="$(arg alignment_store_dir)/alignment.yaml"/>
    <param name="record" value="$(arg record)"/>
    <param name="server_wait" value="$(arg server_wait)"/>
    <param if="$(arg sim)" name="grasp_service" value="/sim_node/grasp"/>
    <param if="$(arg sim)" name="release_service" value="/sim_node/release"/>
    <param unless="$(arg sim)" name="grasp_service" value="$(arg grasp_service)"/>
    <param unless="$(arg sim)" name="release_service" value="$(arg release_service)"/>
    <param name="reset_service" value="/sim_node/reset"/>
  </node>

  <!-- The board for rviz on the robot (sim.launch brings its own, with the cables). -->
  <node unless="$(arg sim)" pkg="harness_learning" type="board_markers" name="board_markers">
    <param name="cables_topic" value=""/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find harness_learning)/rviz/learn.rviz"/>
</launch>
