nodes:
  ÿþ: [0, 0, 0]
  n1: [0, 10, 0]
  n2: [5, 0, 0]
  n3: [5, 10, 0]
pair_groups:
  rod:
    - [ÿþ, n1]
    - [n2, n3]
  string:
    - [ÿþ, n2]
builders:
  rod:
    class: tgRodInfo
    parameters: {density: 2.0, radius: 0.1}
  string:
    class: tgBasicActuatorInfo
    parameters: {stiffness: 100, pretension: 10}
