states: [a, b]
actions: [go
observations: [o]
