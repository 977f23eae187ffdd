# siMLPe (Guo et al., WACV 2023): the non-recurrent MLP baseline, DCT -> MLP blocks along time -> IDCT,
# a residual on the last observed pose (hriml.models.simlpe). t_in, t_out and n_features come from the data.
name: simlpe
net:
  _target_: hriml.models.simlpe.SiMLPe
  n_blocks: 16          # official: 48; 16 keeps CPU training and the ONNX graph small
  norm_axis: spatial    # layer norm over the features (the paper's best) | temporal
  hidden_dim: null      # channels in the blocks; null = the feature dimension (3 x joints), as in the paper
  linear_history: 0     # hriml: > 0 = residual on a linear forecast from that many last frames (0: on the last pose)
canonicalize: translate_yaw   # body frame from the last observed pose: none | translate | translate_yaw
nll_weight: 1.0               # unused (point output)
scale: isotropic              # body-frame coordinates divided by one std (isotropic) or one per axis (per_axis)
loss: mpjpe                   # official: mean joint L2 error; pose_root = pose-relative + neck error
velocity_weight: 1.0          # official: + the velocity term (the same error on frame-to-frame differences)
ridge_alpha: 1e-4             # with net.linear_history > 0: its ridge fit on the training split before training
                              # (penalty relative to the mean feature variance); null = start it at zero
