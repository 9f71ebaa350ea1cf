# Friction preset "magic_formula_snow": Pacejka Magic Formula, "snow" road (docs/model.md §3 item 5, §7).
# mu = sgn(s) D sin(C atan(B|lambda| - E (B|lambda| - atan(B|lambda|))))
model: magic_formula
stiffness_factor: 5.0    # B
shape_factor: 2.0        # C
peak_factor: 0.3         # D
curvature_factor: 1.0    # E
