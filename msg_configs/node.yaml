# Parameters of flycast_node (ros2 run flycast_ros flycast_node --ros-args --params-file
# msg_configs/node.yaml). Keyed /** to apply under any namespace and node name. Units SI,
# frames REP-103; every parameter's type, default, unit and range: flycast_node --help.
/**:
  ros__parameters:
    # scenario: overrides of the file's keys, nested as in a scenario file (on the command
    # line: -p scenario.solver.ds:=0.02); a key not given, or null (as ros2 param dump
    # writes an unset one), keeps the file's value. Changing one at run time lays the line
    # out again.
    # Presets: default (this file) keeps pace in real time on a 2-core machine, coarser
    # than converged; converged (flycast_sim's numerics): -p scenario.solver.ds:=0.02
    # -p scenario.solver.rho_infinity:=0.5 -p scenario.schedule.dt_fine:=0.0004, which
    # keeps pace only where flycast_sim's defaults run well faster than real time. Their
    # distances from the converged cast and their pace: docs/performance.md.
    scenario:
      solver: {discretisation: hermite_simpson, ds: 0.05, time_scheme: generalized_alpha,
               rho_infinity: 0.3}
      schedule: {type: live, dt_fine: 0.001, dt_coarse: 0.005}
    # node-parameters:start (scripts/readme_tables.py --write it)
    # scenario YAML (line, fly, air, solver, schedule; not its rod-tip motion: the rod tip is
    # the input); empty: the package's benchmark; relative: the current folder, else the
    # package's
    scenario_file: ""
    # rod-tip velocity input, geometry_msgs/TwistStamped; non-empty; read-only
    twist_topic: "rod_tip/twist"
    # rod-tip pose input, geometry_msgs/PoseStamped (when pose_enabled); read-only
    pose_topic: "rod_tip/pose"
    # also subscribe to pose_topic and differentiate it; read-only
    pose_enabled: false
    # visualization_msgs/Marker output: the line coloured by tension; non-empty; read-only
    marker_topic: "line/marker"
    # sensor_msgs/PointCloud2 output: x, y, z, s, tension, shear, curvature; non-empty;
    # read-only
    state_topic: "line/state"
    # geometry_msgs/WrenchStamped output: the line's pull on the rod tip; non-empty; read-only
    force_topic: "line/rod_tip_force"
    # frame of the published line (origin at the rod tip's start, the input frame's axes);
    # non-empty
    frame_id: "cast"
    # if non-empty, input in any other frame is dropped
    input_frame_id: ""
    # input-frame axis of the cast's forward direction (+x, -y, ...)
    axis_forward: "+x"
    # input-frame axis pointing up in the cast plane (+z, ...)
    axis_up: "+z"
    # output rate, also the stepping tick; unit Hz; range (0, 1000]
    publish_rate: 60.0
    # share of a tick's period spent stepping at most; range (0, 0.95]
    step_budget: 0.6
    # when the simulation lags the input by more, input time is skipped; unit s; range (0, 60]
    max_lag: 0.2
    # faster input samples are dropped; unit m/s; range (0, 10000]
    max_speed: 80.0
    # without input for this long the line goes on with the clock, the rod tip held still; unit
    # s; range (0, 3600]
    input_timeout: 0.05
    # a stamp jumping back by more resets the line; unit s; range (0, 1e6]
    jump_back_threshold: 1.0
    # out-of-plane speed / in-plane speed above which input is flagged; range [0, 1e6]
    out_of_plane_ratio: 0.5
    # rod-tip samples kept at most; range [2, 1e7]; read-only
    buffer_size: 20000
    # depth of the input subscriptions (a burst this long survives); range [1, 100000];
    # read-only
    input_qos_depth: 1000
    # drawn line width of the marker; unit m; range (0, 10]
    marker_width: 0.01
    # tension drawn red in the marker (green at 0, blue: compression); unit N; range (0, 1e6]
    tension_full_scale: 2.0
    # between /diagnostics messages; unit s; range (0, 3600]; read-only
    diagnostics_period: 1.0
    # std_msgs/Float64MultiArray output: loop metrics (messages.LOOP_FIELDS); non-empty;
    # read-only
    loop_topic: "line/loop"
    # rerun recording: none, rrd[:PATH], spawn, connect[:URL], auto (joined by ,); read-only
    rerun_sink: "none"
    # line frames logged to rerun at most, per simulated second; unit Hz; range (0, 1000]
    rerun_rate: 30.0
    # step the line in a worker process on a core of its own (false: in the node's thread, for a
    # single-core machine); read-only
    solver_process: true
    # without a heartbeat from the solver's process for this long it counts as hung and is
    # restarted (the line laid out again); unit s; range (0, 3600]; read-only
    solver_timeout: 2.0
    # node-parameters:end
