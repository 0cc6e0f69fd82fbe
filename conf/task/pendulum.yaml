# The toy example of S5 / Fig. S2: power of a PD-driven pendulum over the commanded frequency.
name: pendulum
mass: 1.0  # m, kg: the point mass at the end of the rod
length: 0.5  # l, m: rod length (natural frequency sqrt(g/l)/2π = 0.705 Hz)
amplitude: 30.0  # α_0, deg: amplitude of the commanded oscillation
kp: 50.0  # k_p, N m/rad: PD stiffness gain
kd: 0.7  # k_d, N m s/rad: PD damping gain
f_min: 0.2  # Hz: lowest commanded frequency of the sweep
f_max: 2.0  # Hz: highest commanded frequency of the sweep
n_frequencies: 181  # number of frequencies, evenly spaced from f_min to f_max (0.01 Hz steps)
duration_s: 20.0  # simulated seconds per frequency
settle_s: 10.0  # seconds discarded as the transient before power is averaged
dt: 0.005  # s: RK4 integration step
