# ReLU MLP trained with loss + weight * prod_l ||W_l||_2
name: pon
hidden: [8, 8]
weight: 0.001
