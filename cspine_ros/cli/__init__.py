"""Command-line tools of cspine_ros (console scripts declared in setup.py).

- ``cspine-bag`` (:mod:`cspine_ros.cli.bag_tool`): make an IMU bag from a CSV channel export,
  print a bag's summary.
- ``cspine-replay`` (:mod:`cspine_ros.cli.replay`): publish a bag's IMU messages with their timing.
- ``cspine-run`` (:mod:`cspine_ros.cli.run`): bags through the estimator offline → results bag,
  summary.json, timeseries.csv, report.png.
- ``cspine-validate`` (:mod:`cspine_ros.cli.validate`): the NBDL 15 g verification report.
- ``cspine-model`` (:mod:`cspine_ros.cli.model_info`): check a model file, its stable and
  recommended dt.
- ``cspine-demo`` (:mod:`cspine_ros.cli.demo`): a crash bag through the live node, then offline.
- ``cspine_node`` (:mod:`cspine_ros.node`): the live node.
"""
