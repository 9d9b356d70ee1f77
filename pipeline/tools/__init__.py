"""Tools beside the sweep's flow: `simulate` (one walker's trace), `replay` (one dataset row
again, bit for bit), `cycle` (the limit cycle and its Floquet multipliers), `neutral` (the
walking band of phi_c), `calibrate` (CMA-ES), `bench` (kernel and sweep rates) and
`compare` (two datasets). They use the stages; no stage uses them."""
