"""What writing and reading an SSP share: namespaces, names, the error."""
from cosim import validate

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    # libcosim reads its algorithm and base step size from this annotation.
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    # OMSimulator reads the system's type (a fixed-step co-simulation) and
    # step from this one, on the root system; without it, it cannot import
    # the system at all.
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
OMS_ANNOTATION_TYPE = "org.openmodelica"

# FMI 2.0 causality -> SSP connector kind; other causalities get no connector.
_KINDS = {"input": "input", "output": "output", "parameter": "parameter",
          "calculatedParameter": "calculatedParameter"}
_TYPES = ("Real", "Integer", "Boolean")
_BASE_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class SSPError(ValueError):
    """The system cannot be written as, or read from, an SSP."""


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def _split(port):
    try:
        return validate.split_port(port)
    except ValueError as error:
        raise SSPError(str(error)) from None


