"""Many runs of one scene: ensembles of perturbed members (ensemble.py), adversarial scenes
(stress.py)."""
