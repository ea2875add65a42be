states: [a, b]
actions: [go]
observations: [o]
initial: {a: 1.0}
transitions:
  go:
  - [a, b, 1.0]
  - [b, a, 0.7]
  - [b, b, 0.2]
observation:
  '*':
  - [a, o, 1.0]
  - [b, o, 1.0]
