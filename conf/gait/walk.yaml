# Walk: a four-beat gait, a quarter cycle between successive legs (Table S4, S30, made antisymmetric).
name: walk
phase_offsets: [0.0, 0.75, 0.5, 0.25]  # ψ in cycles for FL, FR, HL, HR
