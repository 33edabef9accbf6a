# A task step that an operator can pause and resume: the work (here a wait standing in for a
# skill) runs beside a pause monitor; a pause halts the work, waits for resume and restarts it.
parameters:
  phase: {default: step, description: "value written to /task/phase while the step runs"}
  duration_s: {default: 1.0, description: "how long the work takes [s]"}
  max_pauses: {default: 3, description: "pauses tolerated before the step fails"}
root:
  retry:
    name: "${phase}"
    attempts: $max_pauses
    children:
      - selector:
          name: "${phase}_or_pause"
          memory: true
          children:
            - sequence:
                name: "${phase}_work"
                children:
                  - set_blackboard: {name: "enter_${phase}", key: /task/phase, value: $phase}
                  - parallel:
                      name: "${phase}_until_paused"
                      policy: success_on_one
                      children:
                        - wait: {name: "${phase}_motion", duration_s: $duration_s}
                        - inverter:
                            name: "${phase}_not_paused"
                            children:
                              - failure_is_running:
                                  children:
                                    - event_received: {name: "${phase}_pause", event: pause}
            - sequence:
                name: "${phase}_paused"
                children:
                  - log: {message: "paused during ${phase}; waiting for resume"}
                  - wait_for_event: {name: "${phase}_resume", event: resume}
                  - failure: {name: "${phase}_restart"}
