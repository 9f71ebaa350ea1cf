# Friction preset "burckhardt_wet_asphalt": Burckhardt (1993) pseudo-static map, surface "asphalt, wet"
# (published coefficient table, as reproduced by Kiencke & Nielsen), docs/model.md §3 item 4, §7.
# mu = sgn(s) (c1 (1 - exp(-c2 |lambda|)) - c3 |lambda|) exp(-c4 v)
model: burckhardt
c1: 0.857
c2: 33.822
c3: 0.347
c4: 0.02       # [s/m], docs/model.md §7
