# @package _global_
# market: the root config's defaults (conf/config.yaml, the algo groups) are the market's, as
# measured (docs/market.md): nothing to change. The exact Stackelberg gradient is a variant,
# +experiment=stackelberg_exact.
