# Run the CPG controller without physics (contact = expected stance) and write cpg_trace.csv.
name: cpg
duration: 10.0  # simulated seconds
initial_phases: null  # rad per leg (FL, FR, HL, HR); null: random phases from `seed`
