states: [a, b]
actions: [go]
observations: [o]
initial: {a: 0.6, b: 0.6}
transition: {}
observation: {}
