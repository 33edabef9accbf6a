# Scripted operator for pick_large_box.yaml that aborts: start, then an abort one second into
# the lift (the box half-way up, squeezed between the tips).
events:
  - {at: 0.5, event: start}
  - when: {key: /task/phase, op: eq, value: lift}
    after_s: 1.0
    event: abort
    payload: {reason: scripted abort mid-lift}
