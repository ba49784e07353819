# The TurtleBot3 world (the Nav2 tutorials' map) with the tutorials' start pose and three goals
# among its nine pillars, nearer to farther.
name: tb3_world
map: ../maps/tb3_world.yaml
unknown: wall
start: [-2.0, -0.5, 0.0]
targets: {A: [-0.55, 0.55], B: [0.55, -0.55], C: [1.8, 0.0]}
scenarios:
  1: {target: A, max_steps: 500}
  2: {target: B, max_steps: 600}
  3: {target: C, max_steps: 1000}
