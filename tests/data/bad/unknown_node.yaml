# Pair group 'string' names a node 'n9' that is not defined.
nodes:
  n0: [0, 0, 0]
  n1: [0, 10, 0]
  n2: [5, 0, 0]
  n3: [5, 10, 0]
pair_groups:
  rod:
    - [n0, n1]
    - [n2, n3]
  string:
    - [n0, n2]
    - [n1, n9]
builders:
  rod:
    class: tgRodInfo
    parameters: {density: 1.0, radius: 0.1}
  string:
    class: tgBasicActuatorInfo
    parameters: {stiffness: 100, pretension: 10}
