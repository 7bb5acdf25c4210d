"""The robot log (Sec. V-C, Sec. VI): its schema and validation (:mod:`.schema`), reading and
writing (:mod:`.io`), a simulated exploration run as an emulated log (:mod:`.emulation`), the
analysis (:mod:`.analysis`), and ROS bags in (:mod:`.bag_import`) and out
(:mod:`.bag_export`). The ``pegexplore robot-log`` command: :mod:`pegexplore.cli.robot_log`."""
