states: [a, b]
actions: [go]
observations: [o]
initial: uniform
transitions:
  go: |
    0 1 1.0
    1 7 1.0
observation:
  go: |
    0 0 1.0
    1 0 0.5
