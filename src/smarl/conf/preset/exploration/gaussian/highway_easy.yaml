# The highway preset's Gaussian action noise (conf/preset/highway.yaml; docs/highway.md):
# 0.15 -> 0.02 over the first half. Chosen by algo/exploration/gaussian.yaml for env=highway_easy.
std: 0.15
std_final: 0.02
anneal: 0.5
