# The real Morti over its buses (Raspberry Pi 4), or MuJoCo-fed device emulators behind the same
# buses (bus: emulated). Checked by morti_hardware.options.HardwareOptions.
name: hardware
bus: spi  # spi: the robot's buses (Raspberry Pi); emulated: devices fed by MuJoCo
realtime: false  # emulated only: run on the wall clock (the robot always does)
dry_run: false  # everything but motor output: frames go out with the motors disabled
control_hz: 500.0  # Hz, fixed loop rate on the monotonic clock
contact_every: 2  # control ticks per FootTile sample (250 Hz at 500 Hz)
max_hip_current: null  # A, hip limit below the robot's (null: the robot's)
max_knee_current: null  # A, knee limit below the robot's (null: the robot's)
soft_start_s: 0.5  # s, current limits ramp from 0 to full after arming
homing_current: 0.6  # A, hip current while it seeks its hall switch
homing_timeout_s: 2.0  # s, per direction, before homing is a fault
max_pitch_deg: 30.0  # deg, fall stop: |body pitch| beyond this
rail_limit_m: 0.2  # m, fall stop: the rail's displacement beyond ± this
lost_frames: 1  # consecutive lost frames of one device tolerated; one more: a fault
stale_samples: 0  # FootTile samples without a new conversion tolerated
overrun_tolerance_s: 0.0005  # s, a wake-up later than this after a deadline: overrun
late_periods: 1.0  # control periods: a tick this many periods past its deadline is a fault
driver_timeout_periods: 2.0  # control periods: the boards switch off after this long without a frame
no_contact_s: 1.0  # s, a foot on the ground without contact this long: a fault
max_input_current: 20.0  # A, a board's input current (ACS723) beyond this: a fault
treadmill_gain: 5.0  # 1/s, belt speed per metre of rail displacement
treadmill_integral: 2.0  # 1/s², belt speed per metre-second of rail displacement
max_belt_speed: 1.0  # m/s, belt speed limit
start: ground  # at reset the robot stands on the belt (ground) or is held up (air)
lowering_speed: 0.2  # m/s, emulated: how fast the lift lowers the robot
air_clearance: 0.04  # m, emulated: toes above the belt while held in the air
pressure_noise: 0.02  # kPa, emulated: FootTile pressure noise (std)
bus_latency_s: 0.0  # s, emulated: time each bus transfer takes (a slow bus)
faults: []  # emulated faults: drop_frames, stuck_sensor, late_loop, lost_contact, bus_error
fault_rate: 2.0  # 1/s, emulated: episodes per second of each fault in faults
fault_rates: {}  # 1/s, per-fault rates overriding fault_rate, e.g. {late_loop: 0.5}
fault_start_s: 0.5  # s, emulated: no fault before this rollout time
