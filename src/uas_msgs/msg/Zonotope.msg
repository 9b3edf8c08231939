# A zonotope Z = { c + G a : a in [-1, 1]^m } of dimension n.
string[] dimensions                  # n labels, e.g. ["x", "y", "z"] (position projection, [m] ENU)
float64[] center                     # c, length n
uint32 num_generators                # m
float64[] generators                 # G, n x m, row-major (generators[i*m + j] = G[i, j])
