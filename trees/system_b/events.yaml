# Scripted operator for pick_large_box.yaml: the start event shortly after the run begins.
events:
  - {at: 0.5, event: start}
