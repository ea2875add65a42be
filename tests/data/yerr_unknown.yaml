states: [a, b]
actions: [go]
observations: [o]
initial: {a: 1.0}
transitions:
  go:
  - [a, b, 1.0]
  - [b, c, 1.0]
observation:
  gone:
  - [a, o, 1.0]
  - [b, o, 1.0]
