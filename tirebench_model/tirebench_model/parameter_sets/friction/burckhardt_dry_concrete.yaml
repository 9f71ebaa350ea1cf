# Friction preset "burckhardt_dry_concrete": Burckhardt (1993) pseudo-static map, surface "concrete, dry"
# (published coefficient table, as reproduced by Kiencke & Nielsen), docs/model.md §3 item 4, §7.
# mu = sgn(s) (c1 (1 - exp(-c2 |lambda|)) - c3 |lambda|) exp(-c4 v)
model: burckhardt
c1: 1.1973
c2: 25.168
c3: 0.5373
c4: 0.02       # [s/m], docs/model.md §7
