# What this installation can run (extras, plugins, headless OpenGL, numba cache, CPUs) and how to install what is missing; writes doctor.json.
name: doctor
warm: false  # first compile the numba kernels with a very short rollout on the run's backend (then the first real rollout loads them)
gl_timeout_s: 60.0  # s the OpenGL probe (one offscreen frame in a subprocess) may take before it counts as failed
