# Joint-limit guards of both Pandas, run beside a moving skill: each fails within one servo
# period (or one tick when no reporting controller drives its arm) of a joint coming within
# `margin_rad` of its position limit. They never succeed: the parallel around them succeeds
# with the skill.
name: limit_guards
parameters:
  step: {default: step, description: "name prefix of the guards (the step they watch)"}
  margin_rad: {default: 0.02, description: "trip this close to a joint limit [rad]"}
root:
  parallel:
    name: "${step}_limit_guards"
    children:
      - limit_guard: {name: "${step}_limits_left", arm: left, joint_margin_rad: $margin_rad}
      - limit_guard: {name: "${step}_limits_right", arm: right, joint_margin_rad: $margin_rad}
