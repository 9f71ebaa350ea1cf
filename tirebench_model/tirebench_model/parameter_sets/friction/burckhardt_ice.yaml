# Friction preset "burckhardt_ice": Burckhardt (1993) pseudo-static map, surface "ice"
# (published coefficient table, as reproduced by Kiencke & Nielsen), docs/model.md §3 item 4, §7.
# mu = sgn(s) (c1 (1 - exp(-c2 |lambda|)) - c3 |lambda|) exp(-c4 v)
model: burckhardt
c1: 0.05
c2: 306.39
c3: 0.0
c4: 0.02       # [s/m], docs/model.md §7
