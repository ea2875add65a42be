# No variables: the states are names (one variable called `state`); packed tables.
states: [tiger-left, tiger-right]
actions: [listen, open]
observations: [hear-left, hear-right]
initial: uniform
transitions:
  listen: |
    0 0 1.0
    1 1 1.0
  open: |
    0 0 0.5
    0 1 0.5

    1 0 0.5
    1 1 0.5
observation:
  listen: |
    0 0 0.85
    0 1 0.15
    1 0 0.15
    1 1 0.85
  open:
  - [tiger-left, hear-left, 0.5]
  - [tiger-left, hear-right, 0.5]
  - [tiger-right, hear-left, 0.5]
  - [tiger-right, hear-right, 0.5]
