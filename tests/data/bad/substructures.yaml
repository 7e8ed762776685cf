# Composition of files is not supported by the loader.
substructures:
  prism1:
    path: ../ntrt/3Prism.yaml
  prism2:
    path: ../ntrt/3Prism.yaml
    translation: [0, 10, 0]
bond_groups:
  string:
    prism1/prism2/node_node:
      - [top1, bottom1]
builders:
  string:
    class: tgBasicActuatorInfo
    parameters: {stiffness: 100, pretension: 10}
