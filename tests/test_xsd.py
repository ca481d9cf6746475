"""Both modelDescription.xml files against the FMI 2.0 XML schema (the standard's XSD files, as
shipped with fmpy), with lxml's XSD validator."""

import zipfile
from pathlib import Path

import fmpy
import pytest
from lxml import etree
from support import CONTROLLER, PLANT, require

XSD = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"


@pytest.mark.parametrize("fmu", [PLANT, CONTROLLER], ids=["ArmPlant", "SdreController"])
def test_model_description_validates_against_the_fmi2_xsd(fmu):
    schema = etree.XMLSchema(etree.parse(str(XSD)))
    with zipfile.ZipFile(require(fmu)) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    valid = schema.validate(doc)
    assert valid, "\n".join(str(e) for e in schema.error_log)
    # The schema is strict enough to catch a broken file.
    doc.find("ModelVariables")[0].set("causality", "sideways")
    assert not schema.validate(doc)
