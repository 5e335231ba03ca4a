"""Stage 6, identification: recordings to estimator data, estimation through the estimator
plugins, results with uncertainties, and the noise covariance from a random trajectory."""

__all__: list[str] = []
