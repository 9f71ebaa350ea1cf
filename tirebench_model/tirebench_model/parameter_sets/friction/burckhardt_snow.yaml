# Friction preset "burckhardt_snow": Burckhardt (1993) pseudo-static map, surface "snow"
# (published coefficient table, as reproduced by Kiencke & Nielsen), docs/model.md §3 item 4, §7.
# mu = sgn(s) (c1 (1 - exp(-c2 |lambda|)) - c3 |lambda|) exp(-c4 v)
model: burckhardt
c1: 0.1946
c2: 94.129
c3: 0.0646
c4: 0.02       # [s/m], docs/model.md §7
