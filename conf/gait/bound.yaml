# Bound: front legs together, hind legs half a cycle later (Table S4, S28).
name: bound
phase_offsets: [0.0, 0.0, 0.5, 0.5]  # ψ in cycles for FL, FR, HL, HR
