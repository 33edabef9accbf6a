# The smallest useful tree: log, wait one second of run time, record a flag, check it.
name: hello
parameters:
  wait_s: {default: 1.0, description: "how long to wait [s]"}
root:
  sequence:
    name: hello
    children:
      - log: {message: "hello from ambidex"}
      - wait: {duration_s: $wait_s}
      - set_blackboard: {key: /hello/done, value: true}
      - check_blackboard: {key: /hello/done, op: eq, value: true}
