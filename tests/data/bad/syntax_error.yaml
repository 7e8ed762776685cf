# A flow sequence that is never closed (line 3).
nodes:
  a: [0, 0, 0
  b: [0, 1, 0]
