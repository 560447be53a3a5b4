# Settings that several stages share (pipelines/config.py `StageConfig.SHARED`). Each section is a DVC
# param of every stage that reads it (dvc.yaml), and a profile overrides it under the section's own name
# in conf/profiles/<profile>.yaml. No stage reads another stage's conf file.
bc_tasks:                         # the behaviour-cloning tasks: metaworld_videos and robogpt keep clear of
                                  # them; bc_features, bc, bc_gate, bc_eval, eval_bench and representation_probe use them
  dataset: metaworld_demos        # a robot LeRobot dataset with demo subsets ("1_demo", "3_demos")
  camera: observation.images.corner
  tasks_1_demo:                   # tasks cloned from the "1_demo" subset (must not be pretraining tasks)
    - button-press-topdown-v3
    - door-close-v3
    - drawer-open-v3
    - handle-press-v3
    - plate-slide-v3
    - window-open-v3
  tasks_3_demos:                  # tasks cloned from the "3_demos" subset: the 6 of metaworld_demos' 12
    - button-press-topdown-v3     # tasks that metaworld_videos does not pretrain on (the 7th, reach-v3,
    - door-close-v3               # is left out: 2 cores render 6 tasks' episodes within the budget)
    - drawer-open-v3
    - handle-press-v3
    - plate-slide-v3
    - window-open-v3
bc_grid:                          # the behaviour-cloning policies (seeds, methods, how each is built):
                                  # stages bc_features, bc, bc_gate, bc_eval and eval_bench
  seeds: [0, 1, 2, 3]             # training seeds (every method trains on the same seeds and demos)
  protocols:                      # protocol -> method -> backbone; every method sees the same demos and seeds
    frozen:                       # the field's protocol (R3M, VC-1, Voltron, MVP): the encoder frozen, its
                                  # features of every demo frame cached by stage bc_features, a head trained
      robogpt_2to18: {backbone: robogpt_cnn, init: robogpt_2to18}   # h from stage robogpt (2 -> 18)
      robogpt_2to1:  {backbone: robogpt_cnn, init: robogpt_2to1}    # h from stage robogpt (2 -> 1)
      imagenet:      {backbone: efficientnet}                       # EfficientNet-Lite0, ImageNet weights
      random:        {backbone: robogpt_cnn, init: null}            # RoboGPT's h at its seeded random init
      proprio_only:  {backbone: none}                               # no image: hand xyz + gripper only
    finetuned:                    # end to end from the demos (the backbone's last stages trained)
      robogpt_2to18: {backbone: robogpt_cnn, init: robogpt_2to18}
      scratch:       {backbone: robogpt_cnn, init: null}            # the same network from random init
      proprio_only:  {backbone: none}                               # the same policy as frozen's (no image)
    # the paper profile (conf/profiles/paper.yaml) adds robogpt_2to18_pixel to frozen, and
    # imagenet_finetuned {backbone: efficientnet, finetune_from_block: 0}, robogpt_2to1 and
    # scratch_noproprio {..., proprio: false} to finetuned: 2 cores cannot render their episodes too
  demos_methods:                  # protocol -> demo count -> methods (null = all, [] = none). The default
    frozen:                       # clones the frozen protocol's headline methods from 1 and from 3 demos,
      demos_1: [robogpt_2to18, imagenet, random, proprio_only]   # and RoboGPT 2->1 at 3 demos for stage
      demos_3: [robogpt_2to18, robogpt_2to1, imagenet, random, proprio_only]  # bc_gate (not rolled out:
    finetuned: {demos_1: [], demos_3: []}  # conf/bc_eval.yaml methods). The paper profile adds the
                                  # fine-tuned protocol (the thesis's) and more tasks
  idm:                            # the section 7.3 policy: Phi predicts h(x_{t+1}), Omega gives a_t
    enabled: false                # the paper profile (it pairs consecutive frames: RoboGPT frame_stride 1)
    demos: [3]                    # demo counts it is trained and evaluated on
    predictor: robogpt_2to1       # a RoboGPT variant (frozen, with its frozen h)
  image_size: 64                  # policy input (frames resized from the demos' 128x128)
  efficientnet_input: 128         # EfficientNet-Lite0 input side (the demos' full resolution)
  cnn_frozen_stages: 4            # fine-tuned RoboGPT-CNN backbones (scratch and pretrained alike) keep their 4
                                  # conv stages (1.17M parameters) at initialisation and train h's last layer,
                                  # the projection to the 256-D embedding (1.05M), with the MLP: a step costs a
                                  # fraction of one that trains conv stages too; the paper profile trains all 4: 0
  proprioception: true            # append hand xyz + gripper opening (obs[:4]), as R3M/VC-1's BC (a method's
                                  # `proprio: false` drops it)
  proprio_std_floor: 0.05         # normalisation: each proprioception dimension's demo std, at least this
                                  # (5 cm of hand travel, 5% of the gripper's range). A dimension constant in
                                  # the demos (handle-press's gripper reads 1.0 throughout) would otherwise be
                                  # scaled by 1/0.01, and a held-out 0.96 would reach the head as -4
  head_hidden: 512                # backbone -> LayerNorm -> 4-layer MLP (512) -> 4-D action
  head_layers: 4
  random_shift: 4                 # pixels of random-shift augmentation (online, or precomputed copies)
  aug_copies: 4                   # augmented copies precomputed through a frozen backbone prefix
  seed_offset: 0
robogpt_model:                    # RoboGPTConfig (models/robogpt/model.py): stage robogpt trains it; bc_features and
                                  # bc build its h as a policy backbone
  image_size: 64            # frames are resized to this square (the BC policies use the same)
  emb_dim: 256              # h(x): the representation behaviour cloning starts from
  width: 32
  n_past: 2                 # K = 2 input frames
  d_model: 256
  n_heads: 4
  n_layers: 2
  dropout: 0.0
  loss: latent              # latent: eq. 7.1's embedding targets from an EMA copy of h (stop-gradient),
                            # cosine loss, and a variance/covariance floor on the h the policy reads, so
                            # h cannot collapse onto the arm | pixel (the thesis's experiments; variant
                            # robogpt_2to18_pixel) | embedding (eq. 7.1 with h itself as the target)
  ema: 0.99                 # latent: target <- ema * target + (1 - ema) * h after every step
  var_weight: 1.0           # latent: weight of mean(relu(1 - std of each dimension of h)) over a batch
  cov_weight: 0.04          # latent: weight of the squared off-diagonal covariance of h / emb_dim
  target: residual          # the pixel decoder (the loss of `pixel`; under `latent` a monitor trained on
                            # the detached predictions): residual = the change from the last input frame
                            # (zero at init, so it starts at copy-last-frame) | frame: the frame itself
sherlock_setup:                   # SHERLock's corpora, training, model and bootstrap: stage sherlock trains and
                                  # scores every method with them, stage sherlock_ablations its ablations
  corpora:                        # dataset (conf/paths.yaml) -> which true level to score, and options
    human_corpus:
      level: 0                    # level 0 = recipe steps (YouCook2 `annotations`), the high-level events
    chess_openings:
      level: 1                    # level 1 = variations (level 0 = families): 2 segments per line
      frame_key: observation.board_planes   # exact piece-plane encoding as the frame embedding
      batch_size: 64              # short sequences (a few plies): larger batches
      family_median: true         # reported-only reference: the family's median boundary (training lines)
  seeds: 5                        # training seeds of every learned method (the test videos are the same);
                                  # the ablations train at most these (their full model's runs)
  # ks: the K candidates of protocol (b) for every method alike (one SHERLock model serves every K:
  # the least-squares grouping of its low-level events); protocol (a) uses 4, the paper's K
  ks: [2, 3, 4, 5, 6, 8]
  lows_per_high: 4                # low-level events per high-level event (per sentence with commentary)
  epochs: 80                      # at most; training stops when the validation frame loss has not improved
  patience: 6                     # for `patience` epochs, and the best epoch's weights are kept
  batch_size: 16                  # videos per step (a corpus may set its own, above)
  lr: 0.01                        # Adam
  pca_dim: 64                     # frames are PCA-reduced (fitted on training frames) and standardised
  centre_frames: true             # remove each video's mean frame embedding first (for every method alike)
  bootstrap: 2000                 # paired bootstrap draws (seeds, then test videos)
  bootstrap_seed: 0
  model:                          # SherlockConfig (models/sherlock/model.py) of every method, before the
    d_model: 64                   # method's own changes (pipelines/evaluation/segmentation_methods.py);
    n_heads: 4                    # n_low and n_high are set per run (n_low = n_high * lows_per_high)
    disc_weight: 0.0              # D3TW's own-vs-negatives term (an ablation turns it on)
    sentence_context: 0           # self-attention layers over a transcript's sentence events
    sentence_children: 1          # templates per sentence (chosen on validation videos)
    viterbi_weight: 0.0           # NN-Viterbi's pseudo-label term (an ablation turns it on)
    viterbi_prior: 2.0
    n_layers: 1
    beta: 1.0
    gamma: 0.1                    # soft-DTW smoothing against costs of ~2 between unrelated standardised
    dropout: 0.0                  # frames (squared distance / feature size): a near-hard soft-min
    position_scale: 64.0          # relative places of frames, words and event slots in the sinusoids
