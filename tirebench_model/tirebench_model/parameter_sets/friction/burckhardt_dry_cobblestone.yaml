# Friction preset "burckhardt_dry_cobblestone": Burckhardt (1993) pseudo-static map, surface "cobblestone, dry"
# (published coefficient table, as reproduced by Kiencke & Nielsen), docs/model.md §3 item 4, §7.
# mu = sgn(s) (c1 (1 - exp(-c2 |lambda|)) - c3 |lambda|) exp(-c4 v)
model: burckhardt
c1: 1.3713
c2: 6.4565
c3: 0.6691
c4: 0.02       # [s/m], docs/model.md §7
