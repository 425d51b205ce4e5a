# @package _global_
# Reference lines of Fig. 2: the plain MLP and the product-of-norms regularized MLP.
defaults:
  - paper_data
experiment: fig2_ref
lipschitz:
  exact: false  # lip_exact on the Fig. 2 networks only: bench.studies.paper's time budget
hydra:
  sweeper:
    params:
      method: mlp,pon
      noise: 1,5,10
      seed: 0,1,2,3,4
