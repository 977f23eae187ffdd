# Table 1 row: Time2Vec 64 + AM + RC + Bi-RNN + Seq2Seq, the seed's chosen model; paper: 800 GRUs
name: seq2seq_t2v64
net:
  _target_: hriml.models.seq2seq.Seq2SeqForecaster
  hidden_size: 40
  num_layers: 1
  residual: true
  bidirectional: true
  attention: true
  time2vec: 64          # Time2Vec embedding size k (Eq. 11); 0 = off
  dropout: 0.1          # on the decoder's fully connected layers (seed §III)
  output: point
  input_velocity: true  # encoder also sees frame-to-frame differences (hriml addition, all rows alike)
canonicalize: translate_yaw   # body frame from the last observed pose: none | translate | translate_yaw
nll_weight: 1.0               # mixture NLL weight (gmm output only)
scale: isotropic              # body-frame coordinates divided by one std (isotropic) or one per axis (per_axis)
loss: mse                     # seed: MSE; mpjpe = mean joint error; pose_root = pose-relative + neck error
velocity_weight: 0.0          # siMLPe velocity term (same error on frame-to-frame differences); seed: none
