# FootTile contact faults: samples missed or stuck with a probability per sample and foot.
sensor_dropout:
  enabled: true  # use this perturbation (false: its options are kept, it stays off)
  probability: 0.2  # chance per contact sample (250 Hz) and foot of a faulty reading
  mode: both  # missed (reads no contact), stuck (repeats the last reading), both (half each)
  start_s: 12.0  # s, when the faults begin
  duration_s: 1.0  # s, how long they last
