# A hand-written two-variable model: a robot on a 1x3 corridor and a door that is open or shut.
name: corridor
variables:
  pos: {min: 0, max: 2}
  door: [open, shut]
states: product            # (0,open) (0,shut) (1,open) (1,shut) (2,open) (2,shut)
actions: [left, right, wait]
observations: [on, off]    # `on`/`off` stay names, not booleans
initial:
  - [[0, open], 0.5]
  - ["0,shut", 1/2]
transitions:
  left:
    - [0, 0, 1.0]
    - [1, 1, 1.0]
    - [[1, open], [0, open], 1.0]
    - [[1, shut], [1, shut], 1.0]
    - [[2, open], [1, open], 1.0]
    - [[2, shut], [1, shut], 1.0]
  '*':                      # the default rows for every action: stay put
    - [0, 0, 1.0]
    - [1, 1, 1.0]
    - [2, 2, 1.0]
    - [3, 3, 1.0]
    - [4, 4, 1.0]
    - [5, 5, 1.0]
  right:
    - {from: 0, to: 2, prob: 0.9}
    - {from: 0, to: 0, prob: 0.1}
    - [2, 4, 1.0]
    - [4, 4, 1.0]
observation:
  - [wait, {pos: 2, door: open}, on, 1.0]
  - [wait, "2,shut", off, 1.0]
  - ['*', 0, off, 1]
  - ['*', 1, off, 1]
  - ['*', 2, off, 1]
  - ['*', 3, off, 1]
  - ['*', 4, on, 0.75]
  - ['*', 4, off, 0.25]
  - ['*', 5, off, 1]
unavailable:
  right: [[0, shut]]
meta: {author: tests}
