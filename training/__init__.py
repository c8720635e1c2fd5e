"""Offline training and evaluation: the Social GAN predictor (Gupta et al., CVPR 2018) on ETH/UCY tracks."""
