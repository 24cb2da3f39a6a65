"""The code file of the PCA cells' pyfunc model (MLflow "models from code"): MLflow copies it into the model.

`mlflow.pyfunc.load_model` runs it to get the model object, so loading needs lpvkit installed but
unpickles nothing. Not meant to be imported otherwise.
"""

from mlflow.models import set_model

from lpvkit.tracking.models import ScheduleModel

set_model(ScheduleModel())
