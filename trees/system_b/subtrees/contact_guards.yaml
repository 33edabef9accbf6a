# Guards of the squeezed box, run beside the squeeze and the held motions. The force is the
# momentum observer's estimate (no F/T sensor on system B), read on every servo step from the
# arm's hybrid controller:
# - lost contact: the force fell below `min_force_n` after it first reached it (slip_guard);
# - force out of range: above `max_force_n` (crush_guard);
# - joint limits (limit_guards.yaml).
name: contact_guards
parameters:
  step: {default: step, description: "name prefix of the guards (the step they watch)"}
  min_force_n: {default: 5.0, description: "lost contact below this squeeze force [N]"}
  max_force_n: {default: 25.0, description: "force out of range above this [N]"}
root:
  parallel:
    name: "${step}_guards"
    children:
      - slip_guard: {name: "${step}_contact_left", arm: left, min_force_n: $min_force_n}
      - slip_guard: {name: "${step}_contact_right", arm: right, min_force_n: $min_force_n}
      - crush_guard: {name: "${step}_force_left", arm: left, max_force_n: $max_force_n}
      - crush_guard: {name: "${step}_force_right", arm: right, max_force_n: $max_force_n}
      - include:
          file: limit_guards.yaml
          parameters: {step: $step}
