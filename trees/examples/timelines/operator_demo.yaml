# Scripted operator for operator_demo.yaml: start, a pause and resume during the approach,
# and the release gesture shortly after the tree starts waiting for it.
events:
  - {at: 0.0, command: deadman, value: true}
  - {at: 0.5, event: start}
  - {at: 1.0, event: pause}
  - {at: 1.4, event: resume}
  - when: {key: /task/phase, op: eq, value: await_release}
    after_s: 0.3
    event: release
    payload: {hand: both}
