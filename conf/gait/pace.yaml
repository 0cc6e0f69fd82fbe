# Pace: legs of one side together (Table S4, S29, last row corrected to antisymmetry).
name: pace
phase_offsets: [0.0, 0.5, 0.0, 0.5]  # ψ in cycles for FL, FR, HL, HR
