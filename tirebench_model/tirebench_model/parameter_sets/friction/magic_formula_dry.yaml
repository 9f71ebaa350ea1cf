# Friction preset "magic_formula_dry": Pacejka Magic Formula, "dry" road (docs/model.md §3 item 5, §7).
# mu = sgn(s) D sin(C atan(B|lambda| - E (B|lambda| - atan(B|lambda|))))
model: magic_formula
stiffness_factor: 10.0    # B
shape_factor: 1.9        # C
peak_factor: 1.0         # D
curvature_factor: 0.97    # E
