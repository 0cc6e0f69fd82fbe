# Trot: diagonal legs together (Table S4, S27).
name: trot
phase_offsets: [0.0, 0.5, 0.5, 0.0]  # ψ in cycles for FL, FR, HL, HR
