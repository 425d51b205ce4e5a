# Learning without the state: kernel PCA of the KKL states, calibrated on the labelled instants (methods/kpca_kkl.py)
_target_: methods.kpca_kkl.KpcaKKLConfig
