registration:
  step_gate: '0.7'
