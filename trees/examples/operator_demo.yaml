# Built-in nodes only: an operator-directed task. The operator starts it, may pause and resume
# any step, must keep the dead-man command on, and releases at the end. Run it with
#   ambidex run trees/examples/operator_demo.yaml --events trees/examples/timelines/operator_demo.yaml
name: operator_demo
parameters:
  approach_s: {default: 1.0, description: "time the approach step takes [s]"}
  squeeze_s: {default: 0.5, description: "time the squeeze step takes [s]"}
  release_timeout_s: {default: 3.0, description: "how long to wait for the release gesture [s]"}
exit_event: exit
record: [/task/phase]
root:
  sequence:
    name: task
    children:
      - log: {message: "waiting for the operator's start gesture"}
      - wait_for_event: {name: wait_start, event: start, timeout_s: 10.0}
      - eternal_guard:
          name: deadman
          key: /commands/deadman
          op: eq
          value: true
          children:
            - sequence:
                name: steps
                children:
                  - include:
                      file: subtrees/pausable_step.yaml
                      parameters: {phase: approach, duration_s: $approach_s}
                  - include:
                      file: subtrees/pausable_step.yaml
                      parameters: {phase: squeeze, duration_s: $squeeze_s}
      - set_blackboard: {name: await_release, key: /task/phase, value: await_release}
      - selector:
          name: release_or_timeout
          children:
            - timeout:
                duration_s: $release_timeout_s
                children:
                  - wait_for_event: {name: wait_release, event: release, payload_to: /task/release}
            - log: {message: "no release gesture; releasing anyway", level: warning}
      - set_blackboard: {name: done, key: /task/phase, value: done}
