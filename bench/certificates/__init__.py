"""The certificates stage: LipSDP (:mod:`bench.certificates.lipsdp`), the exact Lipschitz
constant of a ReLU network (:mod:`bench.certificates.exact`) and Theorem 1's bound
(:mod:`bench.certificates.bound`), every number checked before it is reported."""
