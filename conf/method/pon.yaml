# ReLU MLP trained with loss + weight * prod_l ||W_l||_2 (methods/pon.py)
_target_: methods.pon.PONConfig
