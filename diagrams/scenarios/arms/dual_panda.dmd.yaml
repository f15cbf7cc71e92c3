# Two Franka Panda arms on one bus, in Drake's model directives format: each add_model is one
# arm (its links and joints become left/... and right/...), each add_weld puts its root on the
# bus (`world` is the bus frame, where robot.mount places the composed robot).
directives:
- add_model:
    name: left
    file: package://example-robot-data/robots/panda_description/urdf/panda.urdf
- add_weld:
    parent: world
    child: left::panda_link0
    X_PC:
      translation: [0.0, 0.3, 0.0]
      rotation: !Rpy { deg: [0.0, 0.0, 90.0] }
- add_model:
    name: right
    file: package://example-robot-data/robots/panda_description/urdf/panda.urdf
- add_weld:
    parent: world
    child: right::panda_link0
    X_PC:
      translation: [0.0, -0.3, 0.0]
      rotation: !Rpy { deg: [0.0, 0.0, -90.0] }
